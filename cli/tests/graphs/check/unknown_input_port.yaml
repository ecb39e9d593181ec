name: toy
clock: realtime
operators:
  src: { kind: toy_source }
  sink: { kind: toy_sink, inputs: { in: src/out, extra: src/out } }
