env:
  name: babyai
  max_steps: 64
  data_path: null
  mode: text
policy:
  backend: hf
  model: null
  adapter: null
  device: auto
  dtype: float32
  history_window: null
  history_tokens: null
  list_candidates: false
  max_new_tokens: 32
  text_proposals: 3
  proposal_temperature: 1.0
  system_prompt: 'You are an agent in BabyAI, a grid world of rooms with walls, doors,
    keys, balls and boxes. Your goal is to complete the given mission through a series
    of actions:

    - turn left: turn 90 degrees to the left, staying on the same cell

    - turn right: turn 90 degrees to the right, staying on the same cell

    - go forward: take one step forward

    - pick up: pick up the object 1 step forward (you can carry one object)

    - drop: drop the object you carry on the empty cell 1 step forward

    - toggle: open or close the door 1 step forward (a locked door needs the key of
    its colour), or open the box 1 step forward

    Follow these guidelines:

    - Each observation lists what you see: objects with their colour and how many
    steps forward and to your left or right they are, and the nearest wall ahead and
    beside you

    - You reach an object when it is 1 step forward: facing it from the next cell.
    "Go to" is done there; pick up, toggle and drop act on that cell. "Put A next
    to B" means carrying A and dropping it on a cell beside B

    - You see only the cells in front of you and to your sides, not through walls
    or closed doors: turn around and go through doors to find what you cannot see
    yet

    - It does not help to repeat an action when the observation does not change

    - Your response must be exactly one action chosen strictly from provided candidate
    actions'
  action_score: sum
  state_representation: selective
  note_tokens: 64
  critic_model: null
  critic_question: 'Question: does the current state make progress toward the goal?
    Answer yes or no.'
  hf:
    cache_entries: 64
    cache_mb: 2048.0
    scoring: packed
    score_batch: 64
search:
  simulations: 3
  max_depth: 10
  width: 3
  expansion: top_k
  c_puct: 1.0
  prior_temperature: 10.0
  renormalise_prior: true
  puct_form: paper
  critic_threshold: 0.5
  use_critic: true
  gamma: 0.95
  pair_rule: paper
  b_rule: all
  pair_margin: 0.0
  pair_min_visits: 1
  max_moves: 30
  exclude_actions:
  - help
  skip_idle: false
  seed: 0
  memoise: true
train:
  lora_rank: 16
  adapter_dtype: float16
  lora_alpha: 32.0
  lora_dropout: 0.05
  learning_rate: 0.0004
  dpo_learning_rate: 0.0001
  lr_scheduler: cosine
  warmup_ratio: 0.05
  epochs: 1.0
  dpo_epochs: null
  b_epochs: null
  max_steps: null
  batch_size: 1
  grad_accum: 4
  max_length: 4096
  long_rows: trim_history
  beta: 0.5
  loss_type: sigmoid
  rpo_alpha: 0.0
  reference: start
  precompute_reference: true
  dpo_shared_prompt: true
  gradient_checkpointing: false
  logging_steps: 1
  checkpoint_steps: 10
  seed: 0
  device: auto
  dtype: auto
  threads: null
  vision_sft: true
  vision_dpo: false
loop:
  iterations: 1
  expert_split: train
  expert_tasks: 200
  search_split: train
  search_tasks: 40
  task_sample: stratified
  unseen_search_tasks: true
  search_unimitated_tasks: false
  eval_split: test
  eval_limit: 100
  eval_sample: first
  eval_base: true
  eval_base_last: true
  eval_sft_on_b: true
  eval_without_b: false
  eval_text_proposals: null
  heldout_fraction: 0.2
  carry: after_dpo
  b_scope: iteration
  lr_decay: 1.0
  seed: 0
parallel:
  workers: 2
  ray_address: null
  task_timeout: null
  threads_per_worker: null
  gpus_per_worker: 0.0
  batch_tasks: 1
