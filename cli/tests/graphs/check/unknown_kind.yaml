name: toy
clock: realtime
operators:
  src: { kind: toy_sauce }
