"""Every on-disk format armcli reads or writes, and nothing else: versioned, validated on read, written
atomically. :mod:`.atomic` (atomic files and folders), :mod:`.toml_files` (arms, worlds, interface
settings), :mod:`.recording` (input-event recordings), :mod:`.trials` (a session's trials.csv, written and
read), :mod:`.hand_csv` (other labs' hand positions), :mod:`.landmarks` (hand-landmark frames)."""
