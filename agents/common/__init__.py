"""What every subcommand shares: the user's mistakes (:mod:`.errors`) and value parsing (:mod:`.parsing`)."""
