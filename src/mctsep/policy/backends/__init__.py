"""policy/backends"""
