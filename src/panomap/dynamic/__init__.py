"""Moving objects found without labels: returns that other scans see through
(:mod:`panomap.dynamic.freespace`)."""
