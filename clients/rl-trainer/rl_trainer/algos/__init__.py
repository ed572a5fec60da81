"""The learning algorithms beside SB3's: masked DQN, REINFORCE, self-play and callbacks."""
