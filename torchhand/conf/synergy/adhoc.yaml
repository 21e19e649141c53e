name: adhoc
num_synergies: null
