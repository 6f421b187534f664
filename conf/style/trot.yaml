name: trot
