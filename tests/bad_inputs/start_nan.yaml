# NaN in start
# expect-exit: 2
# expect: :12: start[1]: expected a finite number, found .nan (float)
version: 1
name: start_nan
frame: enu
world:
  bounds: {lo: [0, 0, 0], hi: [10, 10, 4]}
  obstacles:
    - {type: box, lo: [4, 4, 0], hi: [5, 6, 3]}
    - {type: sphere, center: [2, 8, 2], radius: 0.5}
start: [1, .nan, 1.5]
goal: [8, 8, 2]
eps: 0.05
