"""Input and output: message definitions, bags, results."""
