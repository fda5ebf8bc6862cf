# an unknown MAVLink URL scheme
# expect-exit: 2
# expect: :15: connection.url: expected a MAVLink URL: udpin://HOST:PORT, udpout://HOST:PORT
version: 1
name: connection_url_banana
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, 1, 1.5]
goal: [8, 8, 2]
eps: 0.05
connection: {url: 'banana://x'}
