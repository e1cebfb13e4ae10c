# sim: populated by its issue
