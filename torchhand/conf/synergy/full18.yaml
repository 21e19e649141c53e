name: full18
num_synergies: null
