"""The stack's data layer: topics, bags, runs."""
