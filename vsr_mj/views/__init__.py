"""What runs leave behind, seen again: the replay of a best, trajectory plots."""
