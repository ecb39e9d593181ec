name: toy
clock: realtime
operators:
  src: { kind: toy_source, params: { period_s: 0.001 } }
  gain: { kind: toy_gain, params: { gain: 5.0e9 }, inputs: { in: src/out } }
