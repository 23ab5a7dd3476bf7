# Each method's own settings, for imuedge-eval and imuedge-deblur alike (one place): the keyword
# arguments of its restorer (imuedge.methods.make_restorer). Change one on the command line
# (options.hl.lam=1000) or bring a file of your own (options=mine, in your hydra.searchpath).
wiener: {nsr: 0.01}
hl: {}
fstep: {lam: 0.5}         # the TLS network's f⁰ alone (fft_deconv's arguments)
