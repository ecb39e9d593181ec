# source (1 kHz) -> transform -> sink, on two machines; the machines' Zenoh configs and the sink's
# output file are given on the command line by the tests.
name: pipe
clock: realtime
lease: 2s
machines:
  a: {}
  b: {}
operators:
  src: { kind: toy_source, machine: a, params: { period_s: 0.001, count: 1000 } }
  gain: { kind: toy_gain, machine: b, params: { gain: 3.0 }, inputs: { in: src/out } }
  sink: { kind: toy_sink, machine: b, inputs: { in: gain/out } }
