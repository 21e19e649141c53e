enabled: false
checkpoint: null
