# A CPU-sized MCTS-EP run on BabyAI in text mode with SmolLM2-135M (issue #20's measured run):
#   mctsep run --config configs/babyai_text_cpu.yaml --out runs/babyai_text_cpu
# Five levels, easiest first (envs/babyai/levels.py). Expert SFT on 200 train tasks (40 seeds per
# level, minigrid's BabyAI bot as the expert), one MCTS-EP iteration on 40 train tasks
# (train seeds are disjoint from test seeds: envs/babyai/tasks.py), SFT on B
# (evaluated: the paper's "w/o DPO"), DPO on P; every stage evaluated on the first 100 test tasks
# (20 held-out seeds x 5 levels), one attempt each, then the base model last.
env:
  name: babyai
  mode: text             # BALROG's BabyAI-Text description of what the agent sees
  max_steps: 64          # BabyAI's horizon for its one-room levels (room_size ** 2)
policy:
  # As the ALFWorld configs: without the candidate list successive prompts extend each other, so
  # a whole trajectory is one {"messages"} SFT row and the prefix cache carries the episode.
  list_candidates: false
  dtype: float32         # a run that spans sessions meets CPUs with and without bf16 kernels
search:
  simulations: 3         # the paper's budget
  max_depth: 10
  width: 3
  max_moves: 30          # the bot's plans are 2-40 steps long
  prior_temperature: 10.0  # as configs/alfworld_cpu.yaml: SFT'd priors are too confident
train:
  learning_rate: 4.0e-4
  dpo_learning_rate: 1.0e-4
  lr_scheduler: cosine
  warmup_ratio: 0.05
  epochs: 1.0
  grad_accum: 4
  reference: start
  precompute_reference: true
  max_length: 4096       # a 64-step episode is ~75 tokens a step
  gradient_checkpointing: false
  adapter_dtype: float16 # rounded when trained: an archive holds exactly what was evaluated
loop:
  iterations: 1
  expert_split: train
  expert_tasks: 200
  search_split: train
  search_tasks: 40
  eval_split: test
  eval_limit: 100        # the split's first 100: seeds 2e9..2e9+19, each through the 5 levels
  eval_sample: first
  eval_sft_on_b: true
  eval_base_last: true   # the base model plays every episode to the cap: its row comes last
  heldout_fraction: 0.2
parallel:
  workers: 2
