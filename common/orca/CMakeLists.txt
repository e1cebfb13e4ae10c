# orca: populated by its issue
