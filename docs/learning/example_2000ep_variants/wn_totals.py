# Per test episode and WN: data sent and energy harvested, from an eval's wn_trace.csv.
import csv, sys
from collections import defaultdict
data = defaultdict(float); harv = defaultdict(float); scheme = {}
for r in csv.DictReader(open(sys.argv[1])):
    k = (int(r['episode']), int(r['wn']))
    data[k] += float(r['data']); harv[k] += float(r['harvested_j']); scheme[k] = r['scheme']
w = csv.writer(open(sys.argv[2], 'w', newline=''))
w.writerow(['scheme', 'episode', 'wn', 'data', 'harvested_j'])
for k in sorted(data):
    w.writerow([scheme[k], k[0], k[1], data[k], harv[k]])
