"""The relocalization method of arXiv 2312.00500: network, weighted Kabsch, losses, training."""
