# Table 3.3's 7 inputs and the two wrist actuators (not in the thesis; docs/synergies.md)
name: adhoc_wrist
num_synergies: null
