name: toy
clock: realtime
operators:
  src: { kind: toy_source }
  gain: { kind: toy_gain, params: { gain: .nan }, inputs: { in: src/out } }
