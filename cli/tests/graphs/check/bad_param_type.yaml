name: toy
clock: realtime
operators:
  src: { kind: toy_source, params: { period_s: fast } }
