name: egg
