# stlpy benchmark RandomMultitarget(num_obstacles=1, num_groups=5, targets_per_group=2, T=25,
# seed=0) (Kurtz & Lin), from vincekurtz/stlpy stlpy/benchmarks/random_multitarget.py: after
# np.random.seed(0), each obstacle is x, y = uniform(0,9), uniform(0,9) -> (x, x+2, y, y+2), then
# each target (group by group) x, y = uniform(0,9), uniform(0,9) -> (x, x+1, y, y+1); the numbers
# below are those draws (numpy's legacy global RNG), full precision. Spec:
#   G[0,T] !O1 & F[0,T] (T1_1 | T1_2) & ... & F[0,T] (T5_1 | T5_2),
# with T = 25 and x0 (5, 2) from examples/multitarget.py.
# Issue 9 settings: 1 s steps, |u| <= 0.5, |v| <= 1; windows inclusive in discrete time.
# Workspace: stlpy's plot limits 0..10.
name: stlpy_random_multitarget
horizon: 25
start: [5.0, 2.0]
workspace: {min: [0, 0], max: [10, 10]}
limits: {velocity: 1.0, acceleration: 0.5}
regions:
  O1: {min: [4.939321535345923, 6.436704297351775], max: [6.939321535345923, 8.436704297351774]}
  T1_1: {min: [5.4248703846447945, 4.903948646972072], max: [6.4248703846447945, 5.903948646972072]}
  T1_2: {min: [3.8128931940501425, 5.813047017599905], max: [4.812893194050142, 6.813047017599905]}
  T2_1: {min: [3.9382849013642325, 8.025957007038718], max: [4.9382849013642325, 9.025957007038718]}
  T2_2: {min: [8.672964844509263, 3.4509736694319995], max: [9.672964844509263, 4.450973669431999]}
  T3_1: {min: [7.125525342743981, 4.76005427777614], max: [8.12552534274398, 5.76005427777614]}
  T3_2: {min: [5.112401049845391, 8.330369744633948], max: [6.112401049845391, 9.330369744633948]}
  T4_1: {min: [0.6393245237809825, 0.7841636973138664], max: [1.6393245237809824, 1.7841636973138664]}
  T4_2: {min: [0.18196557696293147, 7.493578609931442], max: [1.1819655769629316, 8.493578609931442]}
  T5_1: {min: [7.003410758548655, 7.830109334221373], max: [8.003410758548654, 8.830109334221373]}
  T5_2: {min: [8.807565080094877, 7.192427077950512], max: [9.807565080094877, 8.192427077950512]}
spec: "G[0,25] !O1 & F[0,25] (T1_1 | T1_2) & F[0,25] (T2_1 | T2_2) & F[0,25] (T3_1 | T3_2) & F[0,25] (T4_1 | T4_2) & F[0,25] (T5_1 | T5_2)"
