"""The C writer: every file of a generated controller, rendered in memory."""
