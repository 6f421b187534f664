name: tripod
