name: toy
clock: realtime
speed: 3
operators:
  src: { kind: toy_source, params: { count: 0 } }
  gain: { kind: toy_gian, inputs: { in: src/out } }
  sink: { kind: toy_sink, inputs: { in: gain/nothing } }
