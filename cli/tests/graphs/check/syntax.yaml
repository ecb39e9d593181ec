name: toy
operators:
  plant: { kind: toy_plant, inputs: [1, 2 }
