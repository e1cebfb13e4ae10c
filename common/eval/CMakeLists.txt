# eval: populated by its issue
