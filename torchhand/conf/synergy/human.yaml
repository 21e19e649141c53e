name: human
num_synergies: 6
