# Per scheme, test episode and WN: data sent and energy harvested, from an eval's wn_trace.csv.
import csv, sys
from collections import defaultdict
data = defaultdict(float); harv = defaultdict(float)
for r in csv.DictReader(open(sys.argv[1])):
    k = (r['scheme'], int(r['episode']), int(r['wn']))
    data[k] += float(r['data']); harv[k] += float(r['harvested_j'])
w = csv.writer(open(sys.argv[2], 'w', newline=''), lineterminator='\n')
w.writerow(['scheme', 'episode', 'wn', 'data', 'harvested_j'])
for k in sorted(data, key=lambda k: (list(dict.fromkeys(s for s, _, _ in data)).index(k[0]), k[1], k[2])):
    w.writerow([k[0], k[1], k[2], data[k], harv[k]])
