env:
  name: webshop
  max_steps: 15
  data_path: null
  mode: null
policy:
  backend: hf
  model: null
  adapter: null
  device: auto
  dtype: float32
  history_window: null
  history_tokens: null
  list_candidates: false
  max_new_tokens: 64
  text_proposals: 3
  proposal_temperature: 1.0
  system_prompt: 'You are a web shopping agent in an online store. Your goal is to
    buy the product that best matches the given instruction through a series of actions.
    Follow these guidelines:

    - Carefully analyze the instruction: the kind of product, the attributes it must
    have, the options to choose (such as size or color) and the highest price

    - On the search page, search with a short query naming the product and its key
    attributes

    - Among the results, open the product that matches best; go to the next page or
    back to search when none does

    - On a product page, click every option the instruction asks for before you click
    Buy Now

    - Your response must be exactly one action: search[your query] on the search page,
    otherwise one click[...] chosen strictly from provided candidate actions'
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
  pair_margin: 0.0
  pair_min_visits: 1
  max_moves: 15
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
  search_tasks: 200
  task_sample: uniform
  unseen_search_tasks: true
  eval_split: test
  eval_limit: 200
  eval_sample: first
  eval_base: true
  eval_base_last: true
  eval_sft_on_b: true
  eval_without_b: true
  eval_text_proposals: 1
  heldout_fraction: 0.34
  seed: 0
parallel:
  workers: 2
  ray_address: null
  task_timeout: null
  threads_per_worker: null
  gpus_per_worker: 0.0
  batch_tasks: 1
