"""Reserved for the distributed system (see the project issues); empty for now."""
