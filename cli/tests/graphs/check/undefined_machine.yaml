name: toy
clock: realtime
machines:
  robot: { }
operators:
  src: { kind: toy_source, machine: robot }
  sink: { kind: toy_sink, machine: moon, inputs: { in: src/out } }
