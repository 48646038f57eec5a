"""Matplotlib figures of result objects; library code never calls ``plt.show()``."""
