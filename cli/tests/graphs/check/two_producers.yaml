name: toy
clock: realtime
operators:
  a: { kind: toy_source }
  b: { kind: toy_source }
  sink:
    kind: toy_sink
    inputs:
      in: a/out
      in: b/out
