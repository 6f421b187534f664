name: pronk
