"""``rodopt bench``: problems, harness, stress suite and reference answers.

Nothing in the core imports this package; it imports the core.
"""
