name: cube
