"""policy/backends/hf"""
