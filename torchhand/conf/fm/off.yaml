enabled: false
checkpoint: null
critic: state
