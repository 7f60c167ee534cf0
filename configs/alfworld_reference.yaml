# The reference ALFWorld run (issue #19): MCTS-EP against imitation at a size that can show it.
#   mctsep run --config configs/alfworld_reference.yaml --out runs/alfworld_reference \
#       --archive results/<date>-alfworld-reference/run
# Protocol: expert SFT on 1,000 train walkthroughs; two MCTS-EP iterations, each searching 150
# train tasks no earlier iteration searched (stratified by type), SFT on B (evaluated: the paper's
# "w/o DPO"), DPO on P; every stage evaluated on all 140 valid_seen games, one attempt each.
# On a 2-core CPU this takes several sessions: --archive packs the run after every stage (16-bit
# adapters, gzipped trees), so it is committed and continued with --resume on any machine.
env:
  name: alfworld
  max_steps: 30          # as configs/alfworld_cpu.yaml: the paper does not state its cap
policy:
  list_candidates: false # a whole trajectory is one {"messages"} SFT row (configs/alfworld_cpu.yaml)
  # float32, not auto: a run that spans sessions meets machines with and without bf16 kernels,
  # and auto would evaluate some of its episodes in bfloat16 and others in float32
  dtype: float32
search:
  simulations: 3         # the paper's budget ...
  max_depth: 10
  width: 3
  max_moves: 15          # ... with 15 moves per episode (docs/speed.md: 50 costs ~4x more)
  prior_temperature: 10.0
train:
  learning_rate: 4.0e-4
  dpo_learning_rate: 1.0e-4
  lr_scheduler: cosine
  warmup_ratio: 0.05
  epochs: 1.0
  grad_accum: 4
  reference: start
  precompute_reference: true
  max_length: 2048
  gradient_checkpointing: false
  adapter_dtype: float16 # rounded when trained: the archive holds exactly what was evaluated
loop:
  iterations: 2
  expert_split: train
  expert_tasks: 1000
  search_split: train
  search_tasks: 150
  unseen_search_tasks: true
  search_unimitated_tasks: false  # as run: 53 of its 150 searched games are also expert games
  eval_split: valid_seen
  eval_limit: null       # all 140 games
  eval_sample: first
  eval_sft_on_b: true
  eval_without_b: true   # the paper's "w/o B": DPO on iteration 1's P from expert SFT
  eval_base_last: true   # the base row last: the comparisons the run exists for come first
  heldout_fraction: 0.2
parallel:
  workers: 2
