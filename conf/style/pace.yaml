name: pace
