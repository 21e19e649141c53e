name: pen
