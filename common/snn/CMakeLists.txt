# snn: populated by its issue
