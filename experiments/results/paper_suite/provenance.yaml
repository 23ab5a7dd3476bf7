# Where each part of docs/paper-suite.md was measured (read by experiments/paper/paper_suite.py).
table2:
  commit: "8d30b58, 87ebc2f, 0c74033"
  note: "measured 2026-12-16 on the 2-core CPU machine (rows trained and scored two at a time)."
table1:
  commit: "87ebc2f (seed 0 of none and all), 250947f (the other runs; output seed 2 at 819422c)"
  note: "measured 2026-12-16/17 on the 2-core CPU machine, two runs at a time, one torch thread each."
fig4:
  commit: "4d024db-4dfa5b5"
  note: "measured 2026-12-17 on the 2-core CPU machine, two jobs at a time (one torch thread each); one seed per N; the training and evaluation code as at 819422c."
fig7:
  commit: "951d5f3-c4fd761 (×2), 819422c-4dfa5b5 (×2 IRCNN and ×3)"
  note: "measured 2026-12-17 on the 2-core CPU machine, two jobs at a time; the Table 2 checkpoints, no evaluation code changed between these commits."
