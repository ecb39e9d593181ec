name: toy
clock: realtime
operators:
  src: { kind: toy_source, colour: red }
  sink: { kind: toy_sink, inputs: { in: src/out } }
