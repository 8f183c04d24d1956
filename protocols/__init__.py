"""Message types, key expressions, the bus codec and the typed bus of pushlab."""
