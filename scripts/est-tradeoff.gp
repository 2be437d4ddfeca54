# EST's gate sweep as a chart: a frame's cost against its local rays per pixel at each gate, EST off beside them.
# Drawn by scripts/est-timing.sh (CPU time) and scripts/est-instructions.sh (instructions):
#
#   gnuplot -e "data='FILE'; output='PNG'; cost='Y AXIS LABEL'" scripts/est-tradeoff.gp
#
# FILE: "gate rays cost" rows (gnuplot index 0), two blank lines, then one "off rays cost" row (index 1).
set terminal pngcairo size 900,560 font ",10"
set output output
set title "chest-cta trachea path, wall only, quarter-cell footprint, one thread: EST + recovery at each gate\n(--est-min-pixels: no EST in macro-cells with fewer projected pixels per surface cell) against EST off"
set xlabel "local rays per pixel (mean over the frames)"
set ylabel cost
set key bottom left
set grid
set arrow from 1.2, graph 0 to 1.2, graph 1 nohead lc rgb "red" dt 2
set label "the issue's 1.2" at 1.2, graph 0.5 offset 0.5,0 tc rgb "red"
plot data index 0 using 2:3 with linespoints lw 2 pt 7 lc rgb "#7570b3" title "EST + recovery", \
     "" index 0 using 2:3:(sprintf("gate %s", stringcolumn(1))) with labels offset 0,1 notitle, \
     "" index 1 using 2:3 with points pt 5 ps 2 lc rgb "#d95f02" title "EST off"
