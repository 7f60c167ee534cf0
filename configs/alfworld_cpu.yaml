# A CPU-sized MCTS-EP run on ALFWorld with SmolLM2-135M (issue #5's acceptance run):
#   mctsep run --config configs/alfworld_cpu.yaml --out runs/alfworld_cpu
# Sized for a 2-core machine in about two and a half hours: 160 expert walkthroughs, one
# iteration of MCTS on 48 train tasks (two Ray workers), evaluation on 18 valid_seen tasks
# (3 per type). Measured in two parts (results/2026-12-15-alfworld-cpu/README.md): 87 min with 24
# search tasks and reference "base", then 69 min resumed with the settings below, on a CPU with
# AMX, where bfloat16 inference was 2.4x faster than float32. dtype: auto infers in bfloat16 only
# on such a CPU (on an AVX2-only one bfloat16 is 4.6x slower: docs/speed.md); training stays
# float32.
env:
  name: alfworld
  max_steps: 30          # the paper evaluates at 50; 30 keeps a failing episode short on a CPU
policy:
  # Without the candidate list in the prompt, successive prompts extend each other, so a whole
  # trajectory is one {"messages"} SFT row: every action trained in one forward (~15x cheaper
  # per action than a row per step). Actions are still chosen among the admissible ones by prior.
  list_candidates: false
  dtype: auto
search:
  simulations: 3         # the paper's budget ...
  max_depth: 10
  width: 3
  max_moves: 15          # ... but 15 moves per episode instead of 50
  # The SFT'd priors are confident (0.9 / 0.05): at temperature 1 PUCT never tried a second
  # child while simulations failed, so 18 searched tasks gave 42 pairs. Flattened, each move
  # root's three children get a simulation each and P gets a pair wherever their outcomes differ.
  prior_temperature: 10.0
train:
  learning_rate: 4.0e-4
  dpo_learning_rate: 1.0e-4
  lr_scheduler: cosine
  warmup_ratio: 0.05
  epochs: 1.0
  grad_accum: 4
  # pi_ref = the policy entering DPO: pairs start at loss log 2 rather than at the SFT stage's
  # shift (with "base", the first 24 tasks' DPO loss rose within its epoch: 0.93 -> 1.32).
  reference: start
  precompute_reference: true
  max_length: 2048
  gradient_checkpointing: false
loop:
  iterations: 1
  expert_split: train
  expert_tasks: 160
  search_split: train
  search_tasks: 48
  eval_split: valid_seen
  eval_limit: 18
  eval_sample: stratified
  heldout_fraction: 0.34
parallel:
  workers: 2
