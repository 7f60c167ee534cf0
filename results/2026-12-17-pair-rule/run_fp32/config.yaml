env:
  name: alfworld
  max_steps: 30
  data_path: null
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
  action_score: mean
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
  pair_rule: comparable
  pair_margin: 0.0
  pair_min_visits: 1
  max_moves: 15
  exclude_actions:
  - help
  seed: 0
  memoise: true
train:
  lora_rank: 16
  lora_alpha: 32.0
  lora_dropout: 0.05
  learning_rate: 0.0004
  dpo_learning_rate: 0.0001
  lr_scheduler: cosine
  warmup_ratio: 0.05
  epochs: 1.0
  dpo_epochs: null
  max_steps: null
  batch_size: 1
  grad_accum: 4
  max_length: 2048
  long_rows: trim_history
  beta: 0.5
  loss_type: sigmoid
  reference: start
  precompute_reference: true
  gradient_checkpointing: false
  logging_steps: 1
  seed: 0
  device: auto
  dtype: auto
  threads: null
loop:
  iterations: 1
  expert_split: train
  expert_tasks: 160
  search_split: train
  search_tasks: 48
  eval_split: valid_seen
  eval_limit: 18
  eval_sample: stratified
  eval_base: false
  heldout_fraction: 0.34
  seed: 0
parallel:
  workers: 2
  ray_address: null
  task_timeout: null
  threads_per_worker: null
  gpus_per_worker: 0.0
  batch_tasks: 1
