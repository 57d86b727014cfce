"""The roll: turning a held item between the socks by rolling contact, in one or more strokes."""
