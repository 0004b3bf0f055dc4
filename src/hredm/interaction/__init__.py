"""The HREDM loop (Figs. 4 and 14): observe, choose, propose, ask, act, reward, learn; its channels and consent."""
