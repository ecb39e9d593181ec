name: toy
clock: realtime
operators:
  src: { kind: toy_source }
  f: { kind: toy_gain, inputs: { in: g/out } }
  g: { kind: toy_gain, inputs: { in: f/out } }
