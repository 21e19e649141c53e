name: full20
num_synergies: null
