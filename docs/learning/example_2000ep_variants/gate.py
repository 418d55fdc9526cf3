# The gate's per-episode test, per run: from the episodes.csv of single-run evals (one
# `mahdrl eval --checkpoint runs/study_var/V/seedS` each), the share of test episodes that
# meet every constraint (all W WNs at C_min, every UAV above B_U^min, no safety violation),
# and of those that also reach the paper's C_total. Usage:
#   python3 gate.py W C_TOTAL_TARGET LABEL=EVAL_DIR[@SCHEME]... > table.csv
# (SCHEME: the rows of episodes.csv to use, default mahdrl)
import csv, sys
w_n, target = int(sys.argv[1]), float(sys.argv[2])
out = csv.writer(sys.stdout, lineterminator="\n")
out.writerow(['run', 'episodes', 'c_total_mean', 'wn_cmin_met_mean', 'uav_battery_ok_rate',
              'safety_violations_mean', 'constraints_met_rate', 'gate_met_rate'])
for arg in sys.argv[3:]:
    label, folder = arg.split('=', 1)
    folder, _, scheme = folder.partition('@')
    rows = [r for r in csv.DictReader(open(f'{folder}/episodes.csv'))
            if r['scheme'] == (scheme or 'mahdrl')]
    n = len(rows)
    ok = [int(r['wn_cmin_met']) == w_n and r['uav_battery_ok'] == '1'
          and int(r['safety_violations']) == 0 for r in rows]
    gate = [o and float(r['c_total']) >= target for o, r in zip(ok, rows)]
    mean = lambda k: sum(float(r[k]) for r in rows) / n
    out.writerow([label, n, mean('c_total'), mean('wn_cmin_met'), mean('uav_battery_ok'),
                  mean('safety_violations'), sum(ok) / n, sum(gate) / n])
