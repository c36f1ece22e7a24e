"""texel"""
